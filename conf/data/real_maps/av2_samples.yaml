# @package data.synthetic
# Synthetic traffic on real AV2 maps (mind.data.synthetic.real_map) mixed into the procedural scenes:
#   python train.py data=synthetic +data/real_maps=av2_samples
# real_maps: AV2 map JSONs, scenario folders or roots of them (only their maps are read); with a
# full AV2 download point it at its train split (data.synthetic.real_maps=[<av2>/train]). Here the
# four sample maps beside the checkout (their tracks stay the real test set and are never read).
# Scene settings: data.synthetic.real_map (null: mind.data.synthetic.real_map.RealMapConfig defaults).
kinds: [highway, street, intersection, av2_map]
mix: [1.0, 1.0, 1.0, 1.0]
real_maps: ["${paths.root_dir}/../shared/av2_samples"]
