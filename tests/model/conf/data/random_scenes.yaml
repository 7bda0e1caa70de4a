# Tiny random-scene DataModule for model tests (tests/model/scene_factory.py on PYTHONPATH).
_target_: scene_factory.RandomSceneDataModule
num_train: 8
num_val: 4
batch_size: 2
agents: 5
lanes: 6
seed: 0
