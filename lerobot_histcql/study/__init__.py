"""The thesis' study as declarative specs: datasets x methods x seeds through the real commands.

`lerobot-histcql-study run SPEC --out DIR` records and converts each dataset once, trains every run
with `lerobot-histcql-train` and re-evaluates its final and best checkpoints with `lerobot-eval`;
`lerobot-histcql-study report DIR` lays the results out as the thesis' tables and figures.
"""
