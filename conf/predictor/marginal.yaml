# Same network trained with the marginal (per-agent) WTA loss: the Table I baseline.
_target_: mind.model.lit_module.load_predictor
ckpt_path: ${paths.root_dir}/checkpoints/mind_cpu_marginal.ckpt
