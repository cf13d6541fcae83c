"""Who watches a run: writers of records and summaries, plots, progress."""
