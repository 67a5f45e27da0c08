"""Differential test: the engine's traces are bit-for-bit those of the engine before the
event-dispatch rewrite (issue 10). The digests were computed with main at eea0c92
(``mrpatrol.testing.trace_digest`` of ``mrpatrol.simulate``), before the rewrite; a change
here means some run now gives another result — find out why before updating a digest.
MNS and SUNS run with the published weights of ../shared, which never change (the shipped
defaults may be refitted)."""

from __future__ import annotations

import pytest

import mrpatrol
from mrpatrol import generators
from mrpatrol.testing import irregular_graph, trace_digest
from tests.conftest import WEIGHTS, map_path, need

SETTINGS = {
    "ideal": {},
    "loss_delay": {"loss": 0.3, "delay": 1.5},
    "pm_range_noise": {"loss": 0.4, "loss_mode": "per_message", "comm_range": 7.0,
                       "speed_noise": 0.2},
    "slow_range": {"speed": 0.7, "loss": 0.1, "comm_range": 10.0, "delay": 0.5},
}

#: strategy/map/setting/robots/seed → digest (1800 s runs; DIAG_floor1: 3600 s, start set 12_0)
GOLDEN = {
    "cbls/grid/ideal/3/1": "e96d3355d228296f7ea79655bce4896b561c7f01a427632df0cb4166640fcbb3",
    "cbls/irregular/loss_delay/4/2": "f6f3598a6b02f05654bf584f21ec3a29068b3356881c3cc461085c6ae90b755d",
    "cbls/irregular/pm_range_noise/3/3": "9731120773b66707407af08f32d93e65a0ded6ba18906e581c89239b75593069",
    "cbls/grid/slow_range/2/4": "5340fc8db8fdc5a7e978f39f06e7f3b833be48053b09835b60e2e06b7e5c8637",
    "cgg/grid/ideal/3/1": "2a8de5ce316e5bec56cefb1f9ba115b5250aef6e570030f215d1988075e76b3f",
    "cgg/irregular/loss_delay/4/2": "3e536f1ae6bed129d873040b0fde9b84d1433e73f3b1c99647537f29aca21748",
    "cgg/irregular/pm_range_noise/3/3": "d480a20876fe142329e9f191cc3d10daeef92429fbd94eda48f6cbcd5620c53d",
    "cgg/grid/slow_range/2/4": "f88194249ebf983c4405917ba148957bd440ae73995fbcc6677ed07153361bf2",
    "cr/grid/ideal/3/1": "b1fde2864c17068c858948415da8f6d5957b28694c59efa762807eb9d3617e49",
    "cr/irregular/loss_delay/4/2": "12de8746c8461f36bcb0a1b4a91f95557d46974ed3a2ae1ef41e1d9cf14b24ca",
    "cr/irregular/pm_range_noise/3/3": "d2444dad637c7244c932d1bec5ff12ac69e91dea62b1f99dd5a2add03b4e28b7",
    "cr/grid/slow_range/2/4": "04a76c7d44965ef487d44dd586f7912941dd5f73d53b4ce8d100b1add7f3d387",
    "dtag/grid/ideal/3/1": "3b43731195ece4ca78f844c6065d6e0e084fef3abcccb9e5af44accfd55b6f70",
    "dtag/irregular/loss_delay/4/2": "980934c4a8ac22d83c4d23c55be51d4197c11bd3ed222064f44bd272a421b8a2",
    "dtag/irregular/pm_range_noise/3/3": "898012356c9d85e0edf02052bd2e5da679eb4dbf12959dae990f381734300835",
    "dtag/grid/slow_range/2/4": "c158c5cb83a7f2acc971ec953ad08fedf4c6a800cdc98955b50bb4cf9892d3c2",
    "dtap/grid/ideal/3/1": "d5e14d47af060bf5eaa7eaeb123b47515a4d7a18597a3356db6a25c62de7957f",
    "dtap/irregular/loss_delay/4/2": "d94113b10a8564559abfa1d41137c3fb706367bb2d7cfbd232ec83ec99c9bdb6",
    "dtap/irregular/pm_range_noise/3/3": "ceca8ea40a84ae11c8fb98c4de4f68b6bffa12574f4796fe75420a2910618854",
    "dtap/grid/slow_range/2/4": "93bc26140d7743e6c6c898248430bee1e9b0b6817d6d63038a1d3b766fc4109a",
    "er/grid/ideal/3/1": "d64e2711e362c40ccde9f782e391492e5ed673f86e5ba3c634e47c5f0a78198f",
    "er/irregular/loss_delay/4/2": "b2d00aa648052e64ed0ef925b0e3ac3c617b54637777c87320798bc60d870465",
    "er/irregular/pm_range_noise/3/3": "57014405dd0c945e28bae5a0dc3f9542bdce3f15fc38d32a99e8aac232d81c91",
    "er/grid/slow_range/2/4": "336cfa7b35a42e2b444f692f7f8d7b414e666866b6d5a7fe55c2a0b38ae96e11",
    "gbs/grid/ideal/3/1": "04c49f533bb2b5c1d5644e862eb9a35acb16993651d2d88e7bd897650b591a55",
    "gbs/irregular/loss_delay/4/2": "4cc2c94165822e9b44c389aa71f0bc22004dbce8fbcfac7fb879576582a5337b",
    "gbs/irregular/pm_range_noise/3/3": "35a2f2a981e59e29bc3cccc25499a1df900e678388df4de297790a3c6e2115c0",
    "gbs/grid/slow_range/2/4": "bee3db6e1e7dedbd82b875b4aef438d5fb5813e14fb2b981095a233a0a853328",
    "hcr/grid/ideal/3/1": "3b796ff0128b89edcc674fe52528e696455442e562e604aadf90e27b43c24789",
    "hcr/irregular/loss_delay/4/2": "afc55a823e9576d0492c8012a032e1c906461c493d9998292e45792275d7776c",
    "hcr/irregular/pm_range_noise/3/3": "fa54242cdf1167005d17bb5574a1ecb844e24d2566fc6e516c6273308c723632",
    "hcr/grid/slow_range/2/4": "cbee2607b864c0a96e7569766e4ba00982033d002aee5cd31e7f09e9937c2f15",
    "hpcc/grid/ideal/3/1": "5bebe40ef0672ec0e6d7e1c3879e4a1c80fcfb34a8e17a1b24570e7064b74639",
    "hpcc/irregular/loss_delay/4/2": "6126f560af2e0c26bfd45574b63f7f8e0b30be19c877069fc238062f7d2523c3",
    "hpcc/irregular/pm_range_noise/3/3": "f70d5931ba4c394faff5a12ed18678f385349f92fe66efee319ad99cfe689bba",
    "hpcc/grid/slow_range/2/4": "5e42a3420b0fb44e3b02a97f9444ec58b0a671189ec9b2148f69db052dbe7ebe",
    "mns/grid/ideal/3/1": "33b5f0edbea014d3e2d069f2b13e0ddb47c9e3c021fa45dd5a848cb1b3809c37",
    "mns/irregular/loss_delay/4/2": "eda6bd200b9a84192616024d4ed9f7dcb01af0b5d740c8753e2f3560ac84ad94",
    "mns/irregular/pm_range_noise/3/3": "7291cb9218f03dc1072e9a85b9a3bde7d853095c920148c988e8b6eed30b5fc9",
    "mns/grid/slow_range/2/4": "030857e026ed36fc230cd8aaf472bda8ecde38e031588df253e52a649f045c05",
    "msp/grid/ideal/3/1": "4eb4246019be8c19dc326c1886b92e149a5b8d3d1c99716424d63fbb2f940add",
    "msp/irregular/loss_delay/4/2": "674c15ac98b668e32a22b6a2b831d265549f84e1c12f879ecaa012fee5cb2baa",
    "msp/irregular/pm_range_noise/3/3": "29b8cd693edb958115bc9c47e31443fad04b50d671244ec326e99aee287aa044",
    "msp/grid/slow_range/2/4": "466fb832e8947ce0517dfbf8edf57043cb54310b0e5ff83d4fa759b27734fe61",
    "random/grid/ideal/3/1": "dcaa335c40f69aa7687daf36e619620ba70f6eb39b9e1b382b41c00e50299d03",
    "random/irregular/loss_delay/4/2": "2cc80ff9f0b9bb3693aaa53be347eb841625087c8feb71aa3d11f05f83cf1b88",
    "random/irregular/pm_range_noise/3/3": "711b2cc236dc8014635ed4e2c5c2f37067b3d2c47058ce865afb5a0a560c04fe",
    "random/grid/slow_range/2/4": "2cf88526e2e2f88c72cf0ba2b64669d2e8aadbc132008e363031383f2e8b959b",
    "sebs/grid/ideal/3/1": "3deb6e8b3c188a90f411a7c7c2e05bac3ab82dadf3a2a1ef37f52dc9a763b46a",
    "sebs/irregular/loss_delay/4/2": "a3eb6aa928d947922b50ca5b29a47f27e5b3818c5be3779cc177d3959e95a40d",
    "sebs/irregular/pm_range_noise/3/3": "0a7ed597e4ee3da2259162a39d4fa20aa94c22582651630ad473493b7f00e97a",
    "sebs/grid/slow_range/2/4": "30e5ec39b5605accf25996b0dcfec38e129e7801d7b2d77e44a460579cad2df0",
    "suns/grid/ideal/3/1": "52883e66737f54027b81a0e9b0c36f778ab7d59dbad6b75198a9136b0a2f3217",
    "suns/irregular/loss_delay/4/2": "cf6e1cd65886238e2eb22e30194bbecf1605279b123c4f67a2ecc23709f71ca2",
    "suns/irregular/pm_range_noise/3/3": "dcb8246d1cbe7cda6ffabcaa7b4b63eedea2466d7f1825f809fe12d759afc90c",
    "suns/grid/slow_range/2/4": "35824df68cb2fd23cbb7e3c6e4a09e1cf1a58fb3298cfe5045287a2128519bac",
    "mns/DIAG_floor1/ideal/12/0": "d2438053672fa10cf29d23ca850be3bebfd2cc9827f1b097391f832e0f2b35c1",
    # vns (issue 14) was added after the rewrite: digests of its first version with the
    # packaged weights (mrpatrol/models/data/vns.json), pinning them too
    # VNS: the two lossy digests changed when a teammate unheard for δ of travel became
    # "presumed gone" and the weights were refitted under that rule (issue 14, attrition);
    # pm_range_noise changed again with the poor-radio territories (comm range 7 m: a robot
    # hears under a third of its teammates' announcements, VNS.poor_radio)
    "vns/grid/ideal/3/1": "16d7a701abe95bf4ffc19a55d35507336374aa425498c6afa891b72361cb6f03",
    "vns/irregular/loss_delay/4/2": "8114392af8180cfddd537c11794677701c9ca46ea49e2e2e109424d65375575f",
    "vns/irregular/pm_range_noise/3/3": "5eb995950b29ff0051f9f67e06471d0c362bbf9062a8076053a815ec132f02b2",
    "vns/grid/slow_range/2/4": "f99f24acc07e3f3157e3321a5cc39f3ff8d4490af532240b9e5fdf6d0e4fe5a6",
    "suns/DIAG_floor1/ideal/12/0": "d8763f8b511b23402e8f5f277076d63184ba80c32db227a8f36dc8d58e647558",
    "sebs/DIAG_floor1/loss_delay/12/0": "e449ef493446d4bd1b1307cf35bcdde4892065edc0c5853824989c76ae495df5",
    "dtap/DIAG_floor1/loss_delay/12/0": "2e1117896a6d20b4902362c07102fef5d19e333452c8011885ed83132c3fe854",
}


def _graph(name: str):
    if name == "grid":
        return generators.grid(4, 4, 3.0)
    if name == "irregular":
        return irregular_graph()
    return mrpatrol.load_graph(map_path(name))


@pytest.mark.parametrize("key", sorted(GOLDEN))
def test_trace_equals_the_golden_digest(key: str) -> None:
    name, map_name, setting, n, seed = key.split("/")
    diag = map_name == "DIAG_floor1"
    graph = _graph(map_name)
    weights = {"weights": str(need(WEIGHTS))} if name in ("mns", "suns") else {}
    r = mrpatrol.simulate(graph, strategy=name, n_agents=int(n), seed=int(seed), engine="python",
                          duration=3600.0 if diag else 1800.0,
                          starts="DIAG_floor1_12_0" if diag else None, **SETTINGS[setting], **weights)
    got = trace_digest(r.trace)
    assert got == GOLDEN[key], (
        f"{name} on {map_name} with {setting} ({n} robots, seed {seed}): the trace is not "
        f"the one the engine gave before the rewrite ({r.trace.n_visits} visits; digest "
        f"{got[:16]}…, expected {GOLDEN[key][:16]}…)")


def test_the_golden_set_covers_every_strategy() -> None:
    from mrpatrol.strategies import available_strategies

    covered = {k.split("/")[0] for k in GOLDEN}
    missing = set(available_strategies()) - covered - {"probe"}
    assert not missing, f"strategies without a golden trace: {sorted(missing)}"
