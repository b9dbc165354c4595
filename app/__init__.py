"""The NeME workbench app: thin Gradio and viser panels over the ``neme`` library."""
