# Workflow profile Snakemake loads by default (profiles/default): an interrupted run is
# resumed by simply running the same command again (incomplete outputs are rebuilt).
rerun-incomplete: true
printshellcmds: false
