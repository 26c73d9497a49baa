"""Layer 7: figures, the HTML report, 3D replays and the controller comparison (flown through ``quadsim.run``)."""
