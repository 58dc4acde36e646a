# GIWT reproduction pipeline: `snakemake -j2 all [--config profile=tiny|quick|study|paper]`.
# Every parameter comes from the Hydra configs in conf/ (read in workflow/rules/common.smk).
from snakemake.utils import min_version

min_version("9.0")


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/ablation.smk"
include: "workflow/rules/eval.smk"
include: "workflow/rules/fov.smk"
include: "workflow/rules/arena.smk"
include: "workflow/rules/planner.smk"
include: "workflow/rules/fusion_baselines.smk"
include: "workflow/rules/fusion.smk"
include: "workflow/rules/fusion_oracle.smk"
include: "workflow/rules/fusion_split.smk"
include: "workflow/rules/fusion_rcom.smk"
include: "workflow/rules/fusion_plumbing.smk"
include: "workflow/rules/fusion_features.smk"
include: "workflow/rules/fusion_leave.smk"
include: "workflow/rules/fusion_cylinders.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/fusion_summary.smk"


rule all:
    default_target: True
    input:
        rules.summary.input.run,  # get_final_output(), after which the summary is written
        rules.summary.output,


rule fusion:
    # the fusion study (workflow/rules/fusion.smk): its own target, not part of `all`
    input:
        rules.table1_by_neighbours.output,
        rules.neighbour_ablation.output,
        BASELINES_OUTPUTS,
        ORACLE_OUTPUTS,
        SPLIT_PROTOCOL_OUTPUTS,
        RCOM_OUTPUTS,
        PLUMBING_OUTPUTS,
        FEATURES_OUTPUTS,
        LEAVE_OUTPUTS,
        CYLINDER_OUTPUTS,
        rules.fusion_summary.output,  # results/fusion.md
        get_fusion_paper_outputs(),  # results/paper/fusion.{tex,pdf}


# the jobs' MLflow runs are recorded as JSON; they reach the store here, whatever the outcome
onsuccess:
    log_recorded_runs()


onerror:
    log_recorded_runs()

