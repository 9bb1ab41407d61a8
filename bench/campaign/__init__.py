"""Campaigns: a TOML file of experiments (validated before anything moves), run column by column into one
database per run, resumable, ending with the report. See ``bench/campaigns/paper.toml``."""
