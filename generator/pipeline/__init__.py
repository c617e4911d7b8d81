"""From a definition to a sealed dataset folder, and the tools that check and describe one.

- :mod:`generator.pipeline.build` — ``python -m generator build``: definition → scene specs → shards → records;
- :mod:`generator.pipeline.executors` — where shards run (local processes or Ray), FRAME lines back;
- :mod:`generator.pipeline.worker` — the worker process loop: one scene directory rendered and written;
- :mod:`generator.pipeline.verify` — ``python -m generator verify``: every file, hash and value range;
- :mod:`generator.pipeline.compare` — ``python -m generator compare``: two builds agree in their labels;
- :mod:`generator.pipeline.card` — the dataset card (README.md) from dataset.json and the manifest;
- :mod:`generator.pipeline.material_report` — the material targets, measured on the files;
- :mod:`generator.pipeline.cost`, :mod:`generator.pipeline.roomstats` — what a frame costs, how rooms measure;
- :mod:`generator.pipeline.errors` — one line for every OS error a command can meet.

Nothing is imported here: a worker process loads only what it runs.
"""
