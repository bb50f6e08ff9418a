"""The studies (each a main: experiments/*.py call them), the designs they compare and their shared
flags; `dwmr calibrate` is the UMBmark study."""
