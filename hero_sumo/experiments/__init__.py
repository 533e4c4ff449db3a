"""Series and tuning: many (method, seed) runs as subprocesses, what ``compare --train`` and
``compare --tune`` drive. Resumable: a complete run directory is never run again."""
