"""The ontology and rule-file compilers: RDF/OWL (rdflib), OWL/XML, SWRL and its text syntax.

They turn files into Prolog fact text and import no Prolog and nothing of the engine.
"""
