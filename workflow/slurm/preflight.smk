# Checks of a SLURM run before any job is submitted: account and partition set and
# known to the cluster, slurmctld and slurmdbd answering. Runs as `onstart`, so only when the
# workflow executes (not on a dry run, not inside the jobs, which run with --no-hooks).
import ast
import getpass
import os
import shutil
import subprocess

from snakemake.exceptions import WorkflowError

SLURM_HINT = "(on one machine: workflow/slurm/cluster.sh up, then cluster.sh status)"


def get_slurm_default(name):
    """A default resource of the run as the user gave it (profile or --default-resources),
    environment variables expanded; None when unset or naming an unset variable."""
    res = workflow.resource_settings.default_resources
    resource = res.get(name) if res is not None else None
    raw = getattr(resource, "raw", None)
    if raw is None:
        return None
    value = os.path.expandvars(str(raw))
    try:
        value = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        pass
    value = str(value).strip()
    return None if not value or value.startswith("$") else value


def run_slurm_client(*cmd):
    """A SLURM client command's return code and its stdout and stderr together."""
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return 124, f"{cmd[0]} timed out after 60 s"
    return out.returncode, (out.stdout + out.stderr).strip()


def check_slurm_run():
    """Refuse a SLURM run whose account, partition or cluster cannot take jobs, naming the
    field or the daemon."""
    account = get_slurm_default("slurm_account")
    partition = get_slurm_default("slurm_partition")
    for field, value, var in (("slurm_account", account, "GIWT_SLURM_ACCOUNT"),
                              ("slurm_partition", partition, "GIWT_SLURM_PARTITION")):
        if value is None:
            raise WorkflowError(
                f"profiles/slurm: the SLURM {field.split('_')[1]} is not set ({field} of "
                f"default-resources): export {var}=... No job was submitted."
            )
    missing = [c for c in ("sbatch", "sacct", "sinfo", "scontrol", "sacctmgr") if not shutil.which(c)]
    if missing:
        raise WorkflowError(f"profiles/slurm: SLURM client commands not found: {', '.join(missing)}")
    rc, out = run_slurm_client("scontrol", "ping")
    if rc != 0 or "is UP" not in out:
        raise WorkflowError(
            f"profiles/slurm: the SLURM controller slurmctld does not answer (scontrol ping: "
            f"{out or rc}) {SLURM_HINT}. No job was submitted."
        )
    rc, out = run_slurm_client("sacct", "-n", "-X", "-S", "now-1minute")
    if rc != 0:
        raise WorkflowError(
            f"profiles/slurm: the accounting daemon slurmdbd does not answer sacct, which the "
            f"executor polls for job states (sacct: {out}) {SLURM_HINT}. No job was submitted."
        )
    rc, out = run_slurm_client("sinfo", "-h", "-o", "%R %t")
    states = {}
    for line in out.splitlines():
        name, _, state = line.partition(" ")
        states.setdefault(name, []).append(state)
    if partition not in states:
        raise WorkflowError(
            f"profiles/slurm: slurm_partition={partition!r} is not a partition of this cluster "
            f"(sinfo lists: {', '.join(sorted(states)) or 'none'}). No job was submitted."
        )
    if not any(s.rstrip("*~#").startswith(("idle", "mix", "alloc", "comp")) for s in states[partition]):
        raise WorkflowError(
            f"profiles/slurm: no node of partition {partition!r} is up (states: "
            f"{', '.join(states[partition])}): is slurmd running? {SLURM_HINT}. "
            "No job was submitted."
        )
    user = getpass.getuser()
    rc, out = run_slurm_client("sacctmgr", "-n", "-P", "list", "assoc", f"user={user}",
                               "format=account")
    accounts = sorted({a.strip() for a in out.splitlines() if a.strip()})
    if rc != 0 or account.lower() not in {a.lower() for a in accounts}:
        raise WorkflowError(
            f"profiles/slurm: slurm_account={account!r} is not an account of user {user} "
            f"(sacctmgr lists: {', '.join(accounts) or 'none'}). No job was submitted."
        )


onstart:
    if workflow.executor_plugin is not None and workflow.executor_plugin.name == "slurm":
        check_slurm_run()
