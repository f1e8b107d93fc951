"""Campaigns: many simulated flights over dispersions and gains grids (``companion campaign``).

A campaign file (``configs/campaigns/*.yaml``, docs/campaigns.md) names a vehicle, the
controllers and their gains (a file, or a grid over named constants), the references, fixed
simulation settings, a full-factorial ``sweep:`` and random ``dispersions:`` over the fields of
:class:`companion.tools.sim.SimConfig`. Every flight is one call of
:func:`companion.tools.sim.run_simulation`, so a campaign measures what ``companion sim``
measures, and every failure comes with the ``companion sim`` command that replays it.

- :mod:`.distributions`, :mod:`.sim_fields`, :mod:`.gains_variants`, :mod:`.spec`: reading
  and checking the file (every error names the file and the key);
- :mod:`.plan`: the flights, their draws (seeded by the campaign seed and the draw index) and
  the key that identifies each;
- :mod:`.flight`: flying one run into one row; :mod:`.execute`: local processes or a Dask
  cluster, with progress; :mod:`.store`: the journal, the table (Parquet or CSV);
- :mod:`.summary`, :mod:`.plots`, :mod:`.report`: what comes out; :mod:`.bench`:
  ``companion bench campaign``; :mod:`.run`: the whole command.

May import: ``companion.control``, ``companion.config``, ``companion.vehicle``,
``companion.reference``, ``companion.records`` and ``companion.tools`` (the simulator only
through :mod:`companion.tools.sim`). Nothing on the flight path imports this package; dask,
pyarrow and matplotlib are imported only when used.
"""
