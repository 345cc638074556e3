"""Peers measured side by side with warpsph on the same problems (``python -m benchmarks.peers.splishsplash``)."""
