# The training data of the scale runs (checkpoints/README.md "Training at scale") and the synthetic
# split of Table I: the AV2-like synthetic world (data/synthetic_world/av2_like.yaml) mixed with
# synthetic traffic on the four sample maps (data/real_maps/av2_samples.yaml: their maps only),
# 100,000 training and 2,000 validation scenes; the 2,000 test scenes are held out.
#   python -m mind.data.prepare data=synthetic_av2_like data.prepare_workers=2    # the feature cache
#   python train.py model=cpu data=synthetic_av2_like ...
# The same config as data=synthetic +data/synthetic_world=av2_like +data/real_maps=av2_samples
# data.synthetic.mix=[0.3,1.5,8.2,1.1] with those split sizes, so it shares that feature cache.
defaults:
  - synthetic
  - synthetic_world: av2_like
  - real_maps: av2_samples
  - _self_

synthetic:
  # highway, street, intersection, av2_map (the sample maps' share set to the AV2-like world's
  # intersection-heavy mix)
  mix: [0.3, 1.5, 8.2, 1.1]
  num_train: 100000
  num_val: 2000
