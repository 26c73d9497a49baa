"""Layer 4: flying an assembled :class:`~quadsim.sim.setup.Setup` and its typed results.

It takes a Setup (built by :func:`quadsim.assemble.assemble`) and never sees a scenario file, a
Scenario or the command line: :func:`quadsim.sim.fly.fly` flies one setup, the batch modules fly N.
"""
