# Run the workflow on a SLURM cluster: snakemake --profile workflow/profiles/slurm
# (from the repository root, on a node that can run sbatch; needs the executor plugin
# snakemake-executor-plugin-slurm). Each subject's chain ingest -> ... -> report is ONE cluster
# job (a Snakemake group job), so the cluster sees 20 jobs for 20 subjects, not 100.
executor: slurm
jobs: 100                 # at most this many cluster jobs queued or running at once
latency-wait: 60          # shared file systems can show a finished job's files late
keep-going: true
rerun-incomplete: true
printshellcmds: false
show-failed-logs: true

# Every stage of the per-subject chain in the group "subject"; jobs of one subject are connected
# through their files, so each connected chain is one group job, one subject per cluster job.
groups:
  ingest: subject
  model: subject
  plan: subject
  cables: subject
  track: subject
  report: subject
group-components:
  subject: 1              # subjects per cluster job; raise it to pack several into one job

# Per rule (a group job sums runtime over its chain and takes the largest mem_mb and cpus).
default-resources:
  mem_mb: 2000
  runtime: 10             # minutes
  cpus_per_task: 1

# Job status: the plugin uses sacct where accounting is on. Without accounting (as on the test
# cluster of tests/slurm/) pass --slurm-status-command squeue; MinJobAge must then be well above
# 3 x the first status check delay.
slurm-init-seconds-before-status-checks: 20
