# The MIND scene predictor trained with the scene-level (joint) WTA + max-margin loss.
_target_: mind.model.lit_module.load_predictor
ckpt_path: ${ckpt_path}
