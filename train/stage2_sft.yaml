# dynaplan SFT stage 2: LoRA on top of the stage-1 model with the successful perturbed
# trajectories written by `dynaplan synthesize --stage 2 ... --out data/stage2`.
#
#   CUDA_VISIBLE_DEVICES=0,1 FORCE_TORCHRUN=1 llamafactory-cli train train/stage2_sft.yaml
#
# [paper] marks values stated in the paper's appendix, [choice] marks values picked here.
#
# Starting point. The paper says stage 2 "is initialized from the Stage-1 checkpoint" with the
# same LoRA rank/alpha/dropout. Here that checkpoint is the merged stage-1 model written by
# train/stage1_merge.yaml (the same weights vLLM served as the stage-2 synthesis planner), and
# a fresh adapter is trained on it [choice]. To keep training the stage-1 adapter itself
# instead, set model_name_or_path back to Qwen/Qwen3-VL-4B-Thinking and uncomment:
#   adapter_name_or_path: saves/dynaplan-stage1-lora
# (the adapter is then loaded trainable and saved, updated, under output_dir; merge it
# with train/stage2_merge.yaml after pointing that file's model_name_or_path at the base).
# Both variants train 33,030,144 parameters, as the paper reports for each stage.

### model
model_name_or_path: models/dynaplan-stage1   # [paper] start from stage 1 (merged: [choice])
trust_remote_code: true                       # [choice]
image_min_pixels: 3136    # [choice] the paper's inference min_pixels, reused for training
image_max_pixels: 50176   # [choice] the paper's inference max_pixels, reused for training

### method
stage: sft
do_train: true
finetuning_type: lora
lora_rank: 16             # [paper] same as stage 1
lora_alpha: 32            # [paper] same as stage 1
lora_dropout: 0.1         # [paper] same as stage 1
lora_target: q_proj,k_proj,v_proj,o_proj,gate_proj,up_proj,down_proj   # [paper]
freeze_vision_tower: true            # [choice] LLaMA-Factory default
freeze_multi_modal_projector: true   # [choice] LLaMA-Factory default

### dataset
# The stage-2 synthesis output's sft/ folder; its dataset_info.json names `dynaplan_stage2`.
dataset_dir: data/stage2/sft
dataset: dynaplan_stage2
template: qwen3_vl        # [choice]
cutoff_len: 8192          # [choice] the paper's maximum context length (stated for inference)
overwrite_cache: true                 # [choice]
preprocessing_num_workers: 16         # [choice]
dataloader_num_workers: 4             # [choice]

### output
output_dir: saves/dynaplan-stage2-lora   # [choice]
logging_steps: 10                        # [choice]
save_strategy: epoch                     # [choice]
plot_loss: true                          # [choice]
overwrite_output_dir: true               # [choice]
report_to: none                          # [choice]

### train
# [paper] effective batch 8 with gradient accumulation 4 on 2 GPUs; the per-device batch of 1
# is implied by those numbers (8 = 1 x 4 x 2), the paper states it only for stage 1.
per_device_train_batch_size: 1    # [paper, implied]
gradient_accumulation_steps: 4    # [paper]
num_train_epochs: 1.0             # [paper]
learning_rate: 2.0e-5             # [paper]
lr_scheduler_type: cosine         # [paper]
warmup_ratio: 0.05                # [paper]
weight_decay: 0.01                # [paper]
optim: adamw_torch                # [paper] AdamW (stated for stage 1; assumed unchanged)
bf16: true                        # [paper] (stated for stage 1; assumed unchanged)
seed: 42                          # [choice]
ddp_timeout: 180000000            # [choice]
