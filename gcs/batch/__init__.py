"""Batch runs: independent units of work (one scene flown by one drone, one recorded-track window,
one MCAP replay) run in this process or mapped over a Dask cluster, journalled as they finish.

`runner` holds the units and the loop (retry once, resume, Ctrl-C), `journal` the JSON-lines file
that makes a long run resumable, `cluster` the Dask side (a `LocalCluster` of worker processes or
an existing scheduler), `progress` the bar a person reads. Nothing here knows what a unit computes.
"""
