# dpm: make install | make check-system | make run | make test | make test-slurm | make bench
# [ISA=avx2] | make lint
SHELL := /bin/bash
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: install check-system run test test-slurm bench lint clean

install: $(STAMP)

check-system:
	$(PYTHON) envs/check_system.py

# Re-install only when the pins or the package metadata change (idempotent). First what the
# system must provide (Python 3.11 with venv, the EGL/Mesa libraries): missing -> the fix.
$(STAMP): envs/requirements.txt pyproject.toml
	$(PYTHON) envs/check_system.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r envs/requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e . --config-settings editable_mode=compat
	$(PY) -m dpm.pam.fast  # the native kernels (a warning, not a failure, without cc)
	touch $(STAMP)

run: install
	. $(VENV)/bin/activate && snakemake -j2 results/tables/test.csv

# pytest exits 5 when it collected no test: that must fail, not pass silently.
test: install
	. $(VENV)/bin/activate && { python -m pytest -q; rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "pytest collected no tests" >&2; exit 1; fi; exit $$rc; }

test-slurm: install
	. $(VENV)/bin/activate && python -m pytest -q -o addopts= -rP tests/test_slurm.py

bench: install
	. $(VENV)/bin/activate && python -m bench.run $(if $(ISA),--isa $(ISA))

lint: install
	. $(VENV)/bin/activate && ruff check dpm tests bench envs && snakefmt --check Snakefile workflow/rules && snakemake --lint

clean:
	rm -rf results results-tiny results-paper .snakemake
