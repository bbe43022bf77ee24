"""Image analysis of synthetic and real fluorescence frames: one vesicle (measure), fields of
many vesicles (detect_vesicles), microscopy stacks (read_stack, analyze_stack), overlays."""
