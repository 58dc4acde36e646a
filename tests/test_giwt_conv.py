"""Tests of the GIWT message-passing layer: toy graphs, options, exact maths."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from giwt.models import GIWTConv

R_FOV = 2.5  # [m]
VARIANTS = ["paper", "taylor", "geometric", "none", "learned"]
SELF_TERMS = ["paper", "skip", "root"]


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One intra-op thread: OpenMP threads on tiny tensors contend on a shared CPU."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def toy_graph(seed: int = 0):
    """Five nodes: a star 1..4 -> 0 plus the edges 0 -> 1 and 2 -> 3, random features."""
    gen = torch.Generator().manual_seed(seed)
    x = torch.randn(5, 16, generator=gen)
    edge_index = torch.tensor([[1, 2, 3, 4, 0, 2], [0, 0, 0, 0, 1, 3]])
    dist = torch.rand(edge_index.size(1), generator=gen) * R_FOV  # [m]
    cell = torch.tensor([24, 3, 17, 30, 48])
    return x, edge_index, cell, dist


def beta_by_hand(r: float, variant: str) -> float:
    """The beta formulas written out for one distance r [m] (``learned``: the paper's,
    before its learnable scale).
    """
    if variant == "none":
        return 0.0
    if variant == "taylor":
        q = min(r / R_FOV, 1.0)
        return 4 * q / math.pi - 2 * q**3 / (3 * math.pi)
    q = min(r / (2 * R_FOV if variant == "geometric" else R_FOV), 1.0)
    return 1 - 2 * math.acos(q) / math.pi + 2 * q * math.sqrt(1 - q * q) / math.pi


def dense_reference(conv: GIWTConv, x, edge_index, cell, dist) -> torch.Tensor:
    """The layer's output node by node, by hand (docs/design.md#giwt-self-term).

    paper: h_i = ELU(sum_{k in {i} + N(i)} (alpha(i,k) + beta(i,k)) W2 PF(k) + b);
    skip:  h_i + W_s f_i;
    root:  ELU(W_r PF(i) + sum_{j in N(i)} (alpha(i,j) + beta(i,j)) W2 PF(j) + b), alpha
           normalised over {i} + N(i) as in paper;
    beta = learned: s * beta_paper with the layer's scalar s.
    """
    pf = x @ conv.lin.weight.T
    if conv.pos_embedding:
        pf = pf + conv.pos_emb.weight[cell]
    v = pf @ conv.lin2.weight.T
    scale = float(conv.beta_scale) if conv.beta == "learned" else 1.0
    out = []
    for i in range(x.size(0)):
        into_i = [e for e in range(edge_index.size(1)) if int(edge_index[1, e]) == i]
        ks = [i] + [int(edge_index[0, e]) for e in into_i]
        betas = [0.0] + [scale * beta_by_hand(float(dist[e]), conv.beta) for e in into_i]
        scores = torch.stack(
            [
                F.leaky_relu(
                    (conv.att_dst[0] * pf[i]).sum() + (conv.att_src[0] * pf[k]).sum(),
                    conv.negative_slope,
                )
                for k in ks
            ]
        )
        alpha = torch.softmax(scores, dim=0)
        coef = alpha + torch.tensor(betas)
        if conv.self_term == "root":
            own = pf[i] @ conv.lin_root.weight.T
            h = F.elu(own + (coef[1:, None] * v[ks[1:]]).sum(0) + conv.bias)
        else:
            h = F.elu((coef[:, None] * v[ks]).sum(0) + conv.bias)
        if conv.self_term == "skip":
            h = h + x[i] @ conv.lin_skip.weight.T
        out.append(h)
    return torch.stack(out)


class TestGIWTConvOptions:
    """Shapes, repr, attention normalisation and repeatability over every option."""

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", VARIANTS)
    @pytest.mark.parametrize("pos_embedding", [True, False])
    def test_repr_and_shape(self, beta, pos_embedding, self_term):
        """str(layer) names the options; the output is (|V|, F_out)."""
        conv = GIWTConv(
            16, 32, r_fov=R_FOV, beta=beta, pos_embedding=pos_embedding, self_term=self_term
        )
        assert str(conv) == (
            f"GIWTConv(16, 32, beta='{beta}', pos_embedding={pos_embedding}, "
            f"self_term='{self_term}')"
        )
        x, edge_index, cell, dist = toy_graph()
        assert conv(x, edge_index, cell=cell, dist=dist).shape == (5, 32)

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", VARIANTS)
    @pytest.mark.parametrize("pos_embedding", [True, False])
    def test_attention_sums_to_one_per_target(self, beta, pos_embedding, self_term):
        """Alpha over {i} + N(i) sums to 1 for every node, self loops included last."""
        conv = GIWTConv(
            16, 16, r_fov=R_FOV, beta=beta, pos_embedding=pos_embedding, self_term=self_term
        )
        x, edge_index, cell, dist = toy_graph()
        _, (ei, alpha) = conv(x, edge_index, cell=cell, dist=dist, return_attention_weights=True)
        assert ei.shape == (2, edge_index.size(1) + 5)
        assert torch.equal(ei[:, -5:], torch.arange(5).repeat(2, 1))
        sums = torch.zeros(5).index_add_(0, ei[1], alpha)
        torch.testing.assert_close(sums, torch.ones(5))
        assert (alpha > 0).all()

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", VARIANTS)
    def test_fixed_seed_repeats(self, beta, self_term):
        """The same seed gives the same weights and the same output."""
        x, edge_index, cell, dist = toy_graph()
        outs = []
        for _ in range(2):
            torch.manual_seed(7)
            conv = GIWTConv(16, 16, r_fov=R_FOV, beta=beta, self_term=self_term)
            outs.append(conv(x, edge_index, cell=cell, dist=dist))
        assert torch.equal(outs[0], outs[1])

    @pytest.mark.parametrize(
        "self_term, extra",
        [("paper", set()), ("skip", {"lin_skip.weight"}), ("root", {"lin_root.weight"})],
    )
    @pytest.mark.parametrize("beta", ["paper", "learned"])
    def test_parameters_per_variant(self, self_term, extra, beta):
        """Each variant adds exactly its own weights; learned beta starts at scale 1."""
        conv = GIWTConv(16, 8, r_fov=R_FOV, beta=beta, self_term=self_term)
        base = {"lin.weight", "pos_emb.weight", "att_dst", "att_src", "lin2.weight", "bias"}
        scale = {"beta_scale"} if beta == "learned" else set()
        assert {n for n, _ in conv.named_parameters()} == base | extra | scale
        if beta == "learned":
            assert torch.equal(conv.beta_scale.detach(), torch.ones(1))


class TestGIWTConvMaths:
    """The layer computes the paper's equations exactly."""

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", VARIANTS)
    @pytest.mark.parametrize("pos_embedding", [True, False])
    def test_matches_dense_reference(self, beta, pos_embedding, self_term):
        """Output equals the node-by-node evaluation of PF, alpha, beta and h."""
        torch.manual_seed(0)
        conv = GIWTConv(
            16, 8, r_fov=R_FOV, beta=beta, pos_embedding=pos_embedding, self_term=self_term
        )
        torch.nn.init.normal_(conv.bias)  # a non-zero bias must sit inside sigma
        if beta == "learned":
            torch.nn.init.constant_(conv.beta_scale, 0.37)  # a scale != 1 must reach beta
        x, edge_index, cell, dist = toy_graph(1)
        with torch.no_grad():
            got = conv(x, edge_index, cell=cell, dist=dist)
            want = dense_reference(conv, x, edge_index, cell, dist)
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)

    def test_isolated_node_keeps_its_own_feature(self):
        """With no edges, alpha(i,i) = 1 and beta(i,i) = 0: h = ELU(W2 PF(i) + b)."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV)
        x, _, cell, _ = toy_graph()
        empty = torch.empty(2, 0, dtype=torch.long)
        with torch.no_grad():
            got = conv(x, empty, cell=cell, dist=torch.empty(0))
            pf = conv.lin(x) + conv.pos_emb(cell)
            want = F.elu(conv.lin2(pf) + conv.bias)
        torch.testing.assert_close(got, want)

    def test_given_self_loops_are_replaced(self):
        """A self loop in the input (with a distance) changes nothing: beta(i,i) stays 0."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV)
        x, edge_index, cell, dist = toy_graph()
        loops = torch.cat([edge_index, torch.tensor([[0, 2], [0, 2]])], dim=1)
        loop_dist = torch.cat([dist, torch.tensor([2.0, 1.0])])
        torch.testing.assert_close(
            conv(x, loops, cell=cell, dist=loop_dist), conv(x, edge_index, cell=cell, dist=dist)
        )

    def test_beta_raises_far_neighbours_weight(self):
        """With the paper's beta, moving a neighbour from 0 m to R_FOV adds W2 PF(j)."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV, act=torch.nn.Identity())
        x = torch.randn(2, 16)
        edge_index = torch.tensor([[1], [0]])
        cell = torch.tensor([24, 25])
        with torch.no_grad():
            near = conv(x, edge_index, cell=cell, dist=torch.tensor([0.0]))
            far = conv(x, edge_index, cell=cell, dist=torch.tensor([R_FOV]))
            v1 = conv.lin2(conv.lin(x[1]) + conv.pos_emb(cell[1]))
        torch.testing.assert_close(far[0] - near[0], v1, rtol=1e-5, atol=1e-5)

    def test_without_pos_embedding_cells_do_not_matter(self):
        """pos_embedding=False ignores the cells (and needs none)."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV, pos_embedding=False)
        x, edge_index, cell, dist = toy_graph()
        torch.testing.assert_close(
            conv(x, edge_index, cell=cell, dist=dist), conv(x, edge_index, dist=dist)
        )
        with_pe = GIWTConv(16, 8, r_fov=R_FOV, pos_embedding=True)
        assert not torch.allclose(
            with_pe(x, edge_index, cell=cell, dist=dist),
            with_pe(x, edge_index, cell=cell.flip(0), dist=dist),
        )

    @pytest.mark.parametrize("self_term", ["skip", "root"])
    def test_isolated_node_variants(self, self_term):
        """With no edges: skip gives ELU(W2 PF + b) + W_s f, root gives ELU(W_r PF + b)."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV, self_term=self_term)
        x, _, cell, _ = toy_graph()
        empty = torch.empty(2, 0, dtype=torch.long)
        with torch.no_grad():
            got = conv(x, empty, cell=cell, dist=torch.empty(0))
            pf = conv.lin(x) + conv.pos_emb(cell)
            if self_term == "skip":
                want = F.elu(conv.lin2(pf) + conv.bias) + conv.lin_skip(x)
            else:
                want = F.elu(conv.lin_root(pf) + conv.bias)
        torch.testing.assert_close(got, want)

    def test_root_keeps_w2_off_the_node_itself(self):
        """In root, a node's own PF enters only through W_r: with W_r = 0, the leaves of a
        star (no in-edges) output ELU(b), whatever their features.
        """
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV, self_term="root")
        torch.nn.init.normal_(conv.bias)
        x = torch.randn(4, 16)
        edge_index = torch.tensor([[1, 2, 3], [0, 0, 0]])
        cell, dist = torch.tensor([24, 3, 17, 30]), torch.tensor([0.5, 1.0, 2.0])
        with torch.no_grad():
            conv.lin_root.weight.zero_()
            out = conv(x, edge_index, cell=cell, dist=dist)
        torch.testing.assert_close(out[1:], F.elu(conv.bias).expand(3, 8).detach())

    def test_learned_beta_scales_only_the_neighbour_weight(self):
        """beta=learned at scale s equals beta=paper with every beta multiplied by s: at
        s = 1 the outputs of the two layers (same weights) are equal, at s = 0 equal to
        beta=none.
        """
        torch.manual_seed(0)
        learned = GIWTConv(16, 8, r_fov=R_FOV, beta="learned")
        x, edge_index, cell, dist = toy_graph()
        layers = {}
        for variant in ("paper", "none"):
            layers[variant] = GIWTConv(16, 8, r_fov=R_FOV, beta=variant)
            layers[variant].load_state_dict(
                {k: v for k, v in learned.state_dict().items() if k != "beta_scale"}
            )
        with torch.no_grad():
            torch.testing.assert_close(
                learned(x, edge_index, cell=cell, dist=dist),
                layers["paper"](x, edge_index, cell=cell, dist=dist),
            )
            learned.beta_scale.zero_()
            torch.testing.assert_close(
                learned(x, edge_index, cell=cell, dist=dist),
                layers["none"](x, edge_index, cell=cell, dist=dist),
            )

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", ["paper", "learned"])
    def test_gradients_reach_every_parameter(self, self_term, beta):
        """Every weight (W, PE, a, W2, b, and W_s, W_r, s) receives a gradient."""
        torch.manual_seed(0)
        conv = GIWTConv(16, 8, r_fov=R_FOV, self_term=self_term, beta=beta)
        x, edge_index, cell, dist = toy_graph()
        conv(x, edge_index, cell=cell, dist=dist).square().sum().backward()
        for name, p in conv.named_parameters():
            assert p.grad is not None and p.grad.abs().sum() > 0, name


class TestGIWTConvErrors:
    """Bad options and missing inputs are refused with a clear message."""

    def test_unknown_beta(self):
        """An unknown beta variant names the valid ones."""
        with pytest.raises(ValueError, match="paper, taylor, geometric, none"):
            GIWTConv(16, 16, beta="exact")

    def test_unknown_self_term(self):
        """An unknown self_term names the field and the valid ones."""
        with pytest.raises(ValueError, match="self_term 'residual'.*paper, skip, root"):
            GIWTConv(16, 16, self_term="residual")

    def test_missing_dist(self):
        """Beta != none needs the edge distances."""
        x, edge_index, cell, _ = toy_graph()
        with pytest.raises(ValueError, match="distances"):
            GIWTConv(16, 16)(x, edge_index, cell=cell)
        assert GIWTConv(16, 16, beta="none")(x, edge_index, cell=cell).shape == (5, 16)

    def test_missing_cell(self):
        """pos_embedding=True needs the node cells."""
        x, edge_index, _, dist = toy_graph()
        with pytest.raises(ValueError, match="cells"):
            GIWTConv(16, 16)(x, edge_index, dist=dist)


class TestGIWTVariantConfigs:
    """GIWT variants at config level: variant configs build, bad options fail at parse time."""

    @pytest.mark.parametrize(
        "name, self_term", [("giwt", "paper"), ("giwt_skip", "skip"), ("giwt_root", "root")]
    )
    def test_variant_config_builds_its_layer(self, name, self_term):
        """model=<name> builds a GIWTNet whose layer has that self term."""
        from giwt.models import build_model

        model = build_model(name, map_size=21, encoder_channels=[4, 8, 8], feature_dim=32)
        assert model.conv.self_term == self_term and model.conv.beta == "paper"

    @pytest.mark.parametrize(
        "override, field",
        [
            ("model.self_term=residual", "model.self_term"),
            ("model.beta=exact", "model.beta"),
            ("model.pos_embedding=maybe", "model.pos_embedding"),
        ],
    )
    def test_validate_cfg_refuses_bad_option(self, override, field):
        """compose_cfg (validate_cfg) refuses the value, naming the field and the choices."""
        from giwt.config import ConfigError, compose_cfg

        with pytest.raises(ConfigError, match=rf"{field}="):
            compose_cfg(["profile=tiny", override])

    def test_validate_cfg_accepts_every_option(self):
        """Every documented value passes; a variant config composes with learned beta."""
        from giwt.config import compose_cfg
        from giwt.model_options import GIWT_BETAS, validate_model_cfg
        from giwt.model_options import SELF_TERMS as TERMS

        for term in TERMS:
            for beta in GIWT_BETAS:
                validate_model_cfg({"self_term": term, "beta": beta, "pos_embedding": False})
        cfg = compose_cfg(["profile=tiny", "model=giwt_root", "model.beta=learned"])
        assert (cfg.model.name, cfg.model.self_term, cfg.model.beta) == (
            "giwt_root",
            "root",
            "learned",
        )

    def test_ablation_sweep_covers_every_combination(self):
        """+experiment=giwt_ablation expands (with Hydra's own basic sweeper) to the 3 x 5 x
        2 = 30 jobs self_term x beta x pos_embedding, each one valid.
        """
        import itertools

        from hydra import compose, initialize_config_dir
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        from hydra.core.global_hydra import GlobalHydra
        from hydra.core.override_parser.overrides_parser import OverridesParser

        from giwt.config import CONF_DIR
        from giwt.model_options import GIWT_BETAS, validate_model_cfg
        from giwt.model_options import SELF_TERMS as TERMS

        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(
                config_name="config",
                overrides=["+experiment=giwt_ablation"],
                return_hydra_config=True,
            )
        GlobalHydra.instance().clear()
        params = [f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()]
        jobs = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)[
            0
        ]
        combos = {tuple(o.split("=", 1)[1].lower() for o in job) for job in jobs}
        assert len(jobs) == len(combos) == 30
        assert combos == {
            (t, b, p) for t, b, p in itertools.product(TERMS, GIWT_BETAS, ("true", "false"))
        }
        for term, beta, pos in combos:
            validate_model_cfg({"self_term": term, "beta": beta, "pos_embedding": pos == "true"})
        assert cfg.trainer.group == "giwt_ablation" and cfg.model.name == "giwt"
