# Same network trained with the marginal (per-agent) WTA loss: the Table I baseline.
_target_: mind.model.lit_module.load_predictor
ckpt_path: ${paths.root_dir}/checkpoints/mind_cpu_marginal.ckpt
# +predictor.compile=true: torch.compile the forward (faster cycles after a one-off compile of about a
# minute; mind.model.lit_module.load_predictor)
