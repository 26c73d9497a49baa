"""Layer 10 (above run, below sweep): figures, the HTML report, 3D replays and the controller comparison (flown through ``quadsim.run``)."""
