# Cluster runs through snakemake-executor-plugin-slurm (docs/cluster.md):
#   snakemake --workflow-profile profiles/slurm --configfile configs/paper.yaml
# Each job is one sbatch job: threads -> --cpus-per-task, mem_mb -> --mem, runtime (min) -> --time.
executor: slurm
# Jobs queued at once: Slurm starts a queued job as soon as a node frees up.
jobs: 50
printshellcmds: true
show-failed-logs: true
# Shared file systems lag: give an output up to a minute to appear on the submit host.
latency-wait: 60
# Without slurmdbd `sacct` fails and the plugin then waits forever without an error; `squeue`
# works everywhere as long as MinJobAge >= 3 x the init interval below (Slurm's default: 300 s).
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 5

default-resources:
  # "none": submit without -A (clusters without accounting). Put your account here otherwise,
  # and add slurm_partition: <name> if your cluster has no default partition.
  slurm_account: none
  mem_mb: 2000
  runtime: 30

# Sized for configs/paper.yaml: the tiny/quick benchmarks (benchmarks/*.tsv, max_rss and s)
# scaled by the paper's data size, with headroom; the table is in docs/cluster.md. Threads stay
# as the rules declare them (config key `threads`), so a cluster run is byte-identical to a
# local one with the same thread count. GPU: docs/cluster.md.
set-resources:
  babble:
    mem_mb: 2000
    runtime: 30
  simulate:
    mem_mb: 4000
    runtime: 120
  simulate_test:
    mem_mb: 4000
    runtime: 120
  train_ddm:
    mem_mb: 4000
    runtime: 240
  label:
    mem_mb: 4000
    runtime: 60
  label_report:
    mem_mb: 4000
    runtime: 30
  train_pam:
    mem_mb: 16000
    runtime: 1440
  evaluate:
    mem_mb: 8000
    runtime: 120
  figures:
    mem_mb: 8000
    runtime: 60
  tables:
    mem_mb: 4000
    runtime: 30
  video_hri:
    mem_mb: 4000
    runtime: 30
