# No callbacks (quick experiments; nothing is checkpointed).
{}
