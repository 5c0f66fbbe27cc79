"""The command-line programs (installed as ``drill-env-*``; ``scripts/*.py`` run them too)."""
