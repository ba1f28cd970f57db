"""SMAAC training on gridagent's Rust simulator (PyTorch). Run `python -m train --help`."""
