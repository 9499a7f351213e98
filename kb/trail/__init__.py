"""The audit trail: journal, Merkle tree, signed checkpoints, verification, backup and restore.

Imports no Prolog and nothing of the engine: `tracekb verify` runs it alone.
"""
