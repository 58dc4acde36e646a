# Report stage (SPEC 7): figures from saved data, t-SNE, the LaTeX paper and its PDF.


rule fov_figure:
    input:
        csv=rules.fov_sweep.output.csv,
    output:
        pdf=f"{RESULTS}/figures/fov_sweep.pdf",
        png=report(f"{RESULTS}/figures/fov_sweep.png", caption="../report/fov_sweep.rst", category="Figures"),
    log:
        f"{LOGS}/report/fov_figure.log",
    benchmark:
        f"{LOGS}/benchmarks/report/fov_figure.tsv"
    params:
        overrides=get_overrides(),
        figure="fov_sweep",
    script:
        "../scripts/figure.py"


rule ft_hist:
    input:
        episodes=rules.rollout_tables.output.episodes,
    output:
        pdf=f"{RESULTS}/figures/ft_hist.pdf",
        png=report(f"{RESULTS}/figures/ft_hist.png", caption="../report/ft_hist.rst", category="Figures"),
    log:
        f"{LOGS}/report/ft_hist.log",
    benchmark:
        f"{LOGS}/benchmarks/report/ft_hist.tsv"
    params:
        overrides=get_overrides(),
        figure="ft_hist",
    script:
        "../scripts/figure.py"


rule trajectories_figure:
    input:
        trajectories=get_trajectory_files(),
        scenes=expand(rules.eval_scenes.output.scenes, task=list(TASK_POOLS)),
    output:
        pdf=f"{RESULTS}/figures/trajectories.pdf",
        png=report(f"{RESULTS}/figures/trajectories.png", caption="../report/trajectories.rst", category="Figures"),
    log:
        f"{LOGS}/report/trajectories.log",
    benchmark:
        f"{LOGS}/benchmarks/report/trajectories.tsv"
    params:
        overrides=get_overrides(),
        figure="trajectories",
    script:
        "../scripts/figure.py"


rule mode_trace:
    input:
        trajectories=get_mode_trace_file(),
    output:
        pdf=f"{RESULTS}/figures/mode_trace.pdf",
        png=report(f"{RESULTS}/figures/mode_trace.png", caption="../report/mode_trace.rst", category="Figures"),
    log:
        f"{LOGS}/report/mode_trace.log",
    benchmark:
        f"{LOGS}/benchmarks/report/mode_trace.tsv"
    params:
        overrides=get_overrides(),
        figure="mode_trace",
    script:
        "../scripts/figure.py"


rule scene_gallery:
    input:
        scenes=expand(rules.scenes.output.scenes, dataset=get_gallery_datasets()),
    output:
        pdf=f"{RESULTS}/figures/scene_gallery.pdf",
        png=report(f"{RESULTS}/figures/scene_gallery.png", caption="../report/scene_gallery.rst", category="Figures"),
    log:
        f"{LOGS}/report/scene_gallery.log",
    benchmark:
        f"{LOGS}/benchmarks/report/scene_gallery.tsv"
    params:
        overrides=get_overrides(),
        figure="scene_gallery",
    script:
        "../scripts/figure.py"


rule tsne_features:
    input:
        checkpoint=get_tsne_checkpoint(),
        test=get_tsne_split(),
    output:
        npz=f"{RESULTS}/figures/tsne_features.npz",
    log:
        f"{LOGS}/report/tsne_features.log",
    benchmark:
        f"{LOGS}/benchmarks/report/tsne_features.tsv"
    params:
        overrides=get_overrides(),
    script:
        "../scripts/tsne_features.py"


rule tsne_figure:
    input:
        features=rules.tsne_features.output.npz,
    output:
        pdf=f"{RESULTS}/figures/tsne.pdf",
        png=report(f"{RESULTS}/figures/tsne.png", caption="../report/tsne.rst", category="Figures"),
    log:
        f"{LOGS}/report/tsne.log",
    benchmark:
        f"{LOGS}/benchmarks/report/tsne.tsv"
    params:
        overrides=get_overrides(),
        figure="tsne",
    script:
        "../scripts/figure.py"


rule paper_tex:
    input:
        tables=get_paper_tables(),
        figures=get_paper_figures(),
        manifests=get_manifests(),
    output:
        tex=f"{RESULTS}/paper/main.tex",
    log:
        f"{LOGS}/report/paper_tex.log",
    benchmark:
        f"{LOGS}/benchmarks/report/paper_tex.tsv"
    params:
        overrides=get_overrides(),
        figure_names=list(FIGURES),
    script:
        "../scripts/paper_tex.py"


rule paper:
    input:
        tex=rules.paper_tex.output.tex,
        latexmk=get_latexmk,
    output:
        pdf=f"{RESULTS}/paper/main.pdf",
    log:
        f"{LOGS}/report/paper.log",
    benchmark:
        f"{LOGS}/benchmarks/report/paper.tsv"
    params:
        overrides=get_overrides(),
    script:
        "../scripts/paper_pdf.py"
