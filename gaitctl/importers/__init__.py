"""Importers: measurements made elsewhere turned into ordinary run directories."""
