# Local runs (picked up automatically by snakemake as the workflow profile).
cores: 2
printshellcmds: true
show-failed-logs: true
