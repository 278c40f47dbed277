# dynaplan SFT stage 1: LoRA on Qwen3-VL-4B-Thinking with the nominal (planner + guard) traces
# written by `dynaplan synthesize --stage 1 ... --out data/stage1`.
#
#   CUDA_VISIBLE_DEVICES=0,1 FORCE_TORCHRUN=1 llamafactory-cli train train/stage1_sft.yaml
#
# Values tagged [paper] are the ones the paper's appendix ("Training Details") states.
# Values tagged [choice] are not given by the paper and were picked here; change them freely.
# Relative paths are resolved from the directory you start llamafactory-cli in (the one that
# holds data/ and train/).

### model
model_name_or_path: Qwen/Qwen3-VL-4B-Thinking   # [paper] DynaPlanner backbone
trust_remote_code: true                          # [choice]
image_min_pixels: 3136    # [choice] the paper gives min_pixels=3136 for inference; reused for training
image_max_pixels: 50176   # [choice] the paper gives max_pixels=50176 for inference; reused for training

### method
stage: sft
do_train: true
finetuning_type: lora
lora_rank: 16             # [paper]
lora_alpha: 32            # [paper]
lora_dropout: 0.1         # [paper]
# [paper] attention projections and MLP modules, names exactly as the appendix lists them.
# In Qwen3-VL these names exist only in the language model (the vision tower uses qkv/proj/
# linear_fc*), so with the vision tower frozen this yields 36 layers x 16 x 57,344 =
# 33,030,144 trainable parameters, the count the paper reports for each stage.
lora_target: q_proj,k_proj,v_proj,o_proj,gate_proj,up_proj,down_proj
freeze_vision_tower: true            # [choice] LLaMA-Factory default, consistent with the paper's count
freeze_multi_modal_projector: true   # [choice] LLaMA-Factory default, consistent with the paper's count

### dataset
# dataset_dir is the synthesis output's sft/ folder: it holds dataset_info.json (which names
# the dataset `dynaplan_stage1` and points at sharegpt.jsonl) and images/. Relative image
# paths in the records are resolved against media_dir, which defaults to dataset_dir.
dataset_dir: data/stage1/sft
dataset: dynaplan_stage1
template: qwen3_vl        # [choice] LLaMA-Factory's chat template for Qwen3-VL (Thinking variant)
cutoff_len: 8192          # [choice] set to the paper's maximum context length (8192, stated for inference)
overwrite_cache: true                 # [choice]
preprocessing_num_workers: 16         # [choice]
dataloader_num_workers: 4             # [choice]

### output
output_dir: saves/dynaplan-stage1-lora   # [choice]
logging_steps: 10                        # [choice]
save_strategy: epoch                     # [choice]
plot_loss: true                          # [choice]
overwrite_output_dir: true               # [choice]
report_to: none                          # [choice]

### train
# [paper] 2 GPUs x per-device batch 1 x gradient accumulation 2 = effective batch 4
per_device_train_batch_size: 1    # [paper]
gradient_accumulation_steps: 2    # [paper]
num_train_epochs: 2.0             # [paper]
learning_rate: 8.0e-5             # [paper]
lr_scheduler_type: cosine         # [paper]
warmup_ratio: 0.06                # [paper]
weight_decay: 0.03                # [paper]
optim: adamw_torch                # [paper] AdamW
bf16: true                        # [paper]
seed: 42                          # [choice]
ddp_timeout: 180000000            # [choice] long timeout so image preprocessing cannot trip NCCL
