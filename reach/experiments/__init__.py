"""The top floor: code that trains and evaluates many runs (``reach study``, ``reach sweep``,
``reach demo``), above training and eval (docs/ARCHITECTURE.md)."""
