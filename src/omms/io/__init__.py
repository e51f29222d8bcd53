"""Files and folders: one atomic write and one lock (``atomic``), the output folders' rules
(``outdir``), a run folder read back (``runio``)."""
