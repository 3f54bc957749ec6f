# Reference values for tests/test_ordinal.py: random-intercept cumulative logit model (ordinal::clmm),
# R 4.2.2, ordinal 2022.11-16. Run from tests/data: Rscript ordinal_clmm_reference.R > ordinal_clmm_reference_output.txt
suppressMessages(library(ordinal))
options(digits = 15)
d <- read.csv("ordinal_clmm_data.csv", colClasses = c(mas = "character"))
d$mas <- factor(d$mas, levels = c("0", "1", "1+", "2"), ordered = TRUE)
d$subject <- factor(d$subject)
for (q in c(1, 10)) {
  m <- clmm(mas ~ fa + time + kld + (1 | subject), data = d, link = "logit", nAGQ = q,
            control = clmm.control(gradTol = 1e-9, maxIter = 500))
  cat("## nAGQ", q, "\n")
  print(coef(summary(m)))
  cat("## ST\n"); print(unlist(m$ST))
  cat("## logLik\n"); print(logLik(m))
}
