"""CARE-KB: shared-autonomy teleoperation of assistive robot arms on an RDF knowledge base."""

__version__ = "0.1.0"
