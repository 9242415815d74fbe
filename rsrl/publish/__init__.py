"""Publishing: what a reader sees, made from result tables and the statistics on them.

It owns the figure style (`style`), plots on a given axis (`plots`), the figures and views a
page shows (`figures`), tables rounded for reading (`tables`) and typeset (`latex`), the
notebooks executed into pages and the index (`pages`) and the paper bundle (`bundle`). It may
import every stage and the base modules, but not the faces; a study such as the paper hands
its own pages and tables in, so nothing here names one.
"""
