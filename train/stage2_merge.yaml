# Merge the stage-2 adapter into the merged stage-1 model: the result is DynaPlanner.
#
#   llamafactory-cli export train/stage2_merge.yaml
#
# All values [choice]. If you trained stage 2 by continuing the stage-1 adapter (see
# train/stage2_sft.yaml), set model_name_or_path to Qwen/Qwen3-VL-4B-Thinking here.

model_name_or_path: models/dynaplan-stage1
adapter_name_or_path: saves/dynaplan-stage2-lora
template: qwen3_vl
finetuning_type: lora
trust_remote_code: true

export_dir: models/dynaplan-stage2
export_size: 5
export_device: cpu
export_legacy_format: false
