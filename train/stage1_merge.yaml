# Merge the stage-1 LoRA adapter into the base model, giving a plain checkpoint that vLLM can
# serve and that stage 2 starts from.
#
#   llamafactory-cli export train/stage1_merge.yaml
#
# Every value here is [choice]: the paper does not describe how the adapter was exported.

model_name_or_path: Qwen/Qwen3-VL-4B-Thinking
adapter_name_or_path: saves/dynaplan-stage1-lora
template: qwen3_vl
finetuning_type: lora
trust_remote_code: true

export_dir: models/dynaplan-stage1
export_size: 5             # shard size of the written safetensors, in GB
export_device: cpu         # merging on CPU needs no GPU; use auto to merge on a GPU
export_legacy_format: false
