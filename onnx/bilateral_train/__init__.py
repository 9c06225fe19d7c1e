"""Training, export and inspection of the LSTM policies of bilateral control-based imitation
learning (Sasagawa, Sakaino, Tsuji 2021). The ONNX files follow onnx/CONTRACT.md."""
