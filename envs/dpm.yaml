# Conda environment for `snakemake --sdm conda`: Python 3.11 and exactly the pins of
# requirements.txt (the same set `make install` puts into .venv).
name: dpm
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
