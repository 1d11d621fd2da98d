# @package _global_
# The paper's critic (section 3.2.1, eq. 12): per-feature squared error, the twin with the
# lower mean of psi, no layer norm, raw features and raw network inputs. The entropy stays a separate component (eq. 5's
# placement: loss.entropy_in=features). Its measured numbers: docs/results/learning.md.
loss:
  psi_loss: per_feature
  twin_rule: feature_mean
  entropy_in: separate
network:
  layer_norm: false
  standardize_inputs: false
feature_scaling:
  method: none
  weight_l1: null
replay_buffer:
  relabel_goals: 0.0        # the paper relabels no goals
