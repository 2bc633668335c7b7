"""covrl: decentralised coverage control with limited connectivity, on TorchRL."""

__version__ = "0.1.0"
