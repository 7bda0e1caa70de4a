# The MIND scene predictor trained with the scene-level (joint) WTA + max-margin loss.
_target_: mind.model.lit_module.load_predictor
ckpt_path: ${ckpt_path}
# +predictor.compile=true: torch.compile the forward (faster cycles after a one-off compile of about a
# minute; mind.model.lit_module.load_predictor)
