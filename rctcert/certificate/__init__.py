"""The certificate: the single source of truth, and what is done with it.

* :mod:`~rctcert.certificate.document`: :class:`Certificate`, the JSON document, its schema;
* :mod:`~rctcert.certificate.build`: the document laid out from the stages' typed results;
* :mod:`~rctcert.certificate.sections`: its per-item sections (a bound, a threshold, the
  comparison, the reaching-time table, the audit);
* :mod:`~rctcert.certificate.statements`: its sentences (summary, basis, assumptions);
* :mod:`~rctcert.certificate.seal`: the digest that makes an edit visible;
* :mod:`~rctcert.certificate.cache`: unchanged runs served from disk;
* :mod:`~rctcert.certificate.findings`: what a verification found (mismatches, notes);
* :mod:`~rctcert.certificate.recompute`: α and the thresholds the stored bounds imply;
* :mod:`~rctcert.certificate.verify`: re-derive everything a certificate claims, from
  :mod:`~rctcert.certificate.verify_files` (the hashes),
  :mod:`~rctcert.certificate.verify_numbers` (the numbers) and
  :mod:`~rctcert.certificate.verify_proof` (the proof artefact).

Only the document and the seal are imported here (no numerical stack).
"""

from rctcert.certificate.document import SCHEMA, VERDICTS, Certificate, timestamp, versions
from rctcert.certificate.seal import certificate_digest, seal

__all__ = ["SCHEMA", "VERDICTS", "Certificate", "certificate_digest", "seal", "timestamp",
           "versions"]
