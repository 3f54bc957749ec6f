# Reference values for tests/test_mixed.py: the thesis's chapter-3 covariate models (thesis 3.6) and
# Kenward-Roger inference, computed once with R 4.2.2, lme4 1.1.31, lmerTest 3.1.3, pbkrtest 0.5.2, emmeans 1.8.4.1.
# Run from tests/data: Rscript ch3_models_reference.R
# Writes ch3_models_reference_anova.csv (type III tables) and ch3_models_reference_emmeans.csv (marginal means and
# Holm-adjusted pairs, emmeans' default df for lmer models = Kenward-Roger, and Satterthwaite).
suppressMessages({library(lmerTest); library(emmeans); library(pbkrtest)})
options(contrasts = c("contr.sum", "contr.poly"))
ctrl <- lmerControl(optimizer = "bobyqa", optCtrl = list(rhoend = 1e-12, maxfun = 1e5))
fmt <- function(x) formatC(x, digits = 15, format = "g")

# ---- data
ch3 <- read.csv("mixed_ch3_data.csv", colClasses = c(mas_biceps = "character", mas_triceps = "character"))
ch3$target <- factor(ch3$target)
score <- c("0" = 0, "1" = 1, "1+" = 1.5, "2" = 2)
ch3$biceps_score <- unname(score[ch3$mas_biceps])
ch3$triceps_score <- unname(score[ch3$mas_triceps])
ch3$mas_biceps <- factor(ch3$mas_biceps)   # what read.csv(stringsAsFactors = TRUE) gives: levels 0 1 1+ 2
ch3$mas_triceps <- factor(ch3$mas_triceps)
centre <- function(d, cols) { for (c in cols) d[[c]] <- d[[c]] - mean(d[[c]]); d }
ref <- read.csv("mixed_reference_data.csv", stringsAsFactors = TRUE)
stroke <- droplevels(subset(ref, group == "stroke"))
sing <- read.csv("mixed_singular_data.csv", stringsAsFactors = TRUE)

# ---- models: id, formula, data
models <- list()
add <- function(id, f, d) models[[id]] <<- list(formula = f, data = d)
mas_f <- "kld_EE ~ (mas_biceps + mas_triceps) * target + time + fa_EE"
mas_n <- "kld_EE ~ (biceps_score + triceps_score) * target + time + fa_EE"
fma_ee <- "kld_EE ~ fma * target + time + fa_EE"
fma_sa <- "kld_SA ~ fma * target + fa_SA * time"
add("mas_factor", mas_f, ch3)
add("mas_factor_centred", mas_f, centre(ch3, c("time", "fa_EE")))
add("mas_numeric", mas_n, ch3)
add("mas_numeric_centred", mas_n, centre(ch3, c("biceps_score", "triceps_score", "time", "fa_EE")))
add("fma_EE", fma_ee, ch3)
add("fma_EE_centred", fma_ee, centre(ch3, c("fma", "time", "fa_EE")))
add("fma_SA", fma_sa, ch3)
add("fma_SA_centred", fma_sa, centre(ch3, c("fma", "time", "fa_SA")))
add("A", "y ~ group * target", ref)
add("C", "y ~ mas * target + x", stroke)
add("E", "y ~ group * target + x", ref)
add("singular", "y ~ group * target", sing)

anova_rows <- list()
emm_rows <- list()
for (id in names(models)) {
  m <- lmer(as.formula(paste(models[[id]]$formula, "+ (1 | subject)")), data = models[[id]]$data,
            REML = TRUE, control = ctrl)
  for (ddf in c("Satterthwaite", "Kenward-Roger")) {
    a <- anova(m, type = 3, ddf = ddf)
    anova_rows[[length(anova_rows) + 1]] <- data.frame(
      model = id, ddf = ddf, term = rownames(a), num_df = a$NumDF, den_df = fmt(a$DenDF),
      F = fmt(a$`F value`), p = fmt(a$`Pr(>F)`))
  }
  vc <- as.data.frame(VarCorr(m))
  anova_rows[[length(anova_rows) + 1]] <- data.frame(
    model = id, ddf = "fit", term = c("sd_subject", "sd_residual", "REMLcrit"), num_df = NA,
    den_df = NA, F = fmt(c(vc$sdcor, REMLcrit(m))), p = NA)
  factors <- intersect(c("group", "target"), all.vars(as.formula(models[[id]]$formula)))
  for (mode in c("kenward-roger", "satterthwaite")) {
    specs <- list(target = ~ target)
    if ("group" %in% factors) specs <- list(`group:target` = ~ group * target, group = ~ group)
    for (nm in names(specs)) {
      e <- as.data.frame(emmeans(m, specs[[nm]], lmer.df = mode))
      lab <- if ("group" %in% names(e)) paste(e$group, e$target, sep = " | ") else as.character(e$target)
      if (nm == "group") lab <- as.character(e$group)
      emm_rows[[length(emm_rows) + 1]] <- data.frame(model = id, ddf = mode, kind = paste("emmeans", nm),
        label = lab, estimate = fmt(e$emmean), se = fmt(e$SE), df = fmt(e$df), p_adj = NA)
    }
    by <- if ("group" %in% factors) ~ target | group else ~ target
    pr <- as.data.frame(pairs(emmeans(m, by, lmer.df = mode), adjust = "holm"))
    lab <- if ("group" %in% names(pr)) paste(pr$group, pr$contrast, sep = " | ") else as.character(pr$contrast)
    emm_rows[[length(emm_rows) + 1]] <- data.frame(model = id, ddf = mode, kind = "pairs holm", label = lab,
      estimate = fmt(pr$estimate), se = fmt(pr$SE), df = fmt(pr$df), p_adj = fmt(pr$p.value))
  }
}
write.csv(do.call(rbind, anova_rows), "ch3_models_reference_anova.csv", row.names = FALSE)
write.csv(do.call(rbind, emm_rows), "ch3_models_reference_emmeans.csv", row.names = FALSE)

# pbkrtest directly (KRmodcomp of the target term of fma_EE, with the type III contrast lmerTest uses)
m <- lmer(as.formula(paste(fma_ee, "+ (1 | subject)")), data = ch3, REML = TRUE, control = ctrl)
L <- lmerTest:::get_contrasts_type3(m)$target
kr <- KRmodcomp(m, L)
cat("## KRmodcomp fma_EE target\n"); print(kr$test, digits = 15)
cat("## vcovAdj fma_EE diagonal\n"); print(diag(as.matrix(vcovAdj(m))), digits = 15)
cat("## sessionInfo\n"); print(sapply(c("lme4", "lmerTest", "pbkrtest", "emmeans"), function(p) as.character(packageVersion(p))))
