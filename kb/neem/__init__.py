"""Episodic memory on the engine: episodes (NEEMs), their exports, the audit report, evidence blobs."""
