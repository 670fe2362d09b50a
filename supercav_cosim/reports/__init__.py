"""The reports: the paper's figures and REPRODUCTION.md (``reproduction``), docs/BEYOND.md (``beyond_the_paper``,
with what the campaigns' tables say: ``campaign_findings``), the figures they share (``figures``) and their
prose (``templates/``)."""
