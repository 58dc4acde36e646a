$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Snakemake --config keys of the GIWT workflow. Every model/data parameter lives in the
  Hydra configs (conf/); Snakemake only picks the profile and passes Hydra override strings.
type: object
properties:
  profile:
    type: string
    enum: [tiny, quick, study, paper]
    description: scale profile (conf/profile/NAME.yaml); quick when omitted
  overrides:
    type: array
    items:
      type: string
      pattern: "^[+~]?[A-Za-z_][A-Za-z0-9_.]*=.*$"
    description: extra Hydra overrides applied to every stage, e.g. ["data.scenes=20"]
additionalProperties: false
