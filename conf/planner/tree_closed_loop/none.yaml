# No closed-loop changes: the tree preset's own settings (nn_cp, ss, bf_srch; Table II for every planner).
