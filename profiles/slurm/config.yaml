# Cluster runs through snakemake-executor-plugin-slurm (docs/cluster.md):
#   snakemake --workflow-profile profiles/slurm [--configfile configs/paper.yaml]
# Each rule is one sbatch job (cpus-per-task = threads, --mem = mem_mb, --time = runtime).
executor: slurm
jobs: 50
printshellcmds: true
show-failed-logs: true
# Shared file systems lag: give an output up to a minute to appear on the submit host.
latency-wait: 60
# Without slurmdbd `sacct` fails and the plugin then waits forever without an error; squeue
# works everywhere as long as MinJobAge >= 3 x the init interval below (Slurm's default 300 s).
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 5

default-resources:
  # "none": submit without -A (clusters without accounting). Put your account here otherwise.
  slurm_account: none
  mem_mb: 1000
  runtime: 30

# Sized from benchmarks/*.tsv of the quick and tiny profiles (max_rss, s) with headroom;
# see docs/cluster.md for the table. Threads stay as the rules declare them, so a cluster run
# is byte-identical to a local one with the same thread count.
set-resources:
  babble:
    mem_mb: 1000
    runtime: 30
