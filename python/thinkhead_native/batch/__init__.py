"""Batch rendering on a Dask cluster: a jobs file in, videos and exports out, a manifest of what
was done (docs/batch.md). The command is ``python -m thinkhead_native.batch``; `jobs` reads the
jobs file, `worker` is what runs on the workers (the warm heads), `runner` the client's loop,
`manifest` its record of finished jobs."""
