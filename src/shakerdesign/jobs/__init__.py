"""Job files: the schema every table is validated against (:mod:`.schema`) and the objects of a
design built from it (:mod:`.job`: ``sd.load_job``, ``sd.demo_job``)."""
