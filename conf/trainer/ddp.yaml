# Lightning DDP: multi-GPU by default; `trainer.accelerator=cpu trainer.devices=2` runs on CPU
# (gloo). Multi-node: set num_nodes and launch through torchrun or SLURM.
defaults:
  - gpu
  - _self_
strategy: ddp
devices: 4
num_nodes: 1
sync_batchnorm: false
use_distributed_sampler: true
