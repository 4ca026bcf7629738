"""acrov_core: simulator, controllers and analysis of the AC-ROV mini ROV.

Pure numerics: nothing here imports the web server.
"""

__version__ = "0.1.0"
