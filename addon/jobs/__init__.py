"""The jobs: one request of a verb or an operator, from checked arguments to its files
(render_job, sim_job, report_job and quality_report / report_page, regress), with the files
they write (frame_files, exr_child, png_file, svg_plot, sim_cache) and the limits they share.
Below the CLI and the Blender verbs, above the model (strands, render, sim, formats): a job
never imports addon.cli or addon.blender."""
