"""Execution: experiments as data, run over seeds and backends into verified tables on disk.

It owns the registry of experiments (`registry`: TOML sweeps and their configurations), the runs
of one configuration as a tidy episode table (`runs`), the runner that splits them into cached
units and runs them on local cores or Dask (`runner`, `cache`; a worker imports only `units`),
the parquet store with its integrity records (`store`, checked by `verify`) and the results of
one experiment as a page reads them (`results`). It may import the model and the statistics (a
registry's claims are statistics' specs) and the base modules, never publishing, the paper or
the faces.
"""
