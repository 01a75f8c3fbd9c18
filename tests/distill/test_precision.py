from de_distill.distill.precision import autocast_bf16, cpu_has_amx_bf16


def test_auto_mixed_precision_follows_the_cpus_amx_flag(tmp_path):
    amx, avx512 = tmp_path / "amx", tmp_path / "avx512"
    amx.write_text("processor\t: 0\nflags\t\t: fpu avx512f avx512_bf16 amx_bf16 amx_tile\n")
    avx512.write_text("processor\t: 0\nflags\t\t: fpu avx512f avx512bw amx_bf16x\n")
    assert cpu_has_amx_bf16(amx) and not cpu_has_amx_bf16(avx512)
    assert not cpu_has_amx_bf16(tmp_path / "missing")
    assert autocast_bf16("bf16") and not autocast_bf16("no")
    assert autocast_bf16("auto") == cpu_has_amx_bf16()
